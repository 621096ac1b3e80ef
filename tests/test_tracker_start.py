"""Finding the person and holding on, whatever the room and the start: known answers for each
failure case of issue 8, on ray-cast scenes (test_tracker_scene) of an ellipsoid person who is
not made of the model's cylinders.

Each scene says where the person truly is; the tests assert where the tracker starts (or that
it gives no track at all) and how far its joints are from the truth after a few frames.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import open3d as o3d
import pytest
from scipy.spatial import cKDTree
from test_tracker_scene import (CAMERA, POSTURES, background, ellipsoid_body, posed, tof_cloud,
                                true_points)

from voodoo_cli.config import Config
from voodoo_cli.tracker.batch import backward_filled
from voodoo_cli.tracker.evidence import surface_with_normals
from voodoo_cli.tracker.initialise import Start, find_start
from voodoo_cli.tracker.measurements import BodyPoints, FreePoints, Measurements
from voodoo_cli.tracker.model import BodyModel, rotation_from_vector
from voodoo_cli.tracker.tracker import Tracker

UPPER_BODY = ("vc7", "l_shoulder", "r_shoulder", "l_elbow", "r_elbow")


def box(size, corner) -> o3d.geometry.TriangleMesh:
    return o3d.geometry.TriangleMesh.create_box(*size).translate(corner)


def floor() -> o3d.geometry.TriangleMesh:
    return box((8.0, 8.0, 0.01), (-4.0, 0.0, -0.01))


def measured(cloud, stamp=0.0, camera=CAMERA, body=None) -> Measurements:
    m = Measurements(stamp=stamp, free=[FreePoints.make(cloud, source="tof")],
                     viewpoints={"tof": np.asarray(camera, dtype=float)})
    if body is not None:
        m.body.append(BodyPoints.make(body, source="tof"))
    return m


def person(bends=None, xy=(0.0, 3.0), scale=1.0, yaw=-np.pi / 2):
    model = BodyModel.from_config(Config().model).scaled(scale)
    rot, trans = posed(model, xy, yaw, bends or {})
    return model, rot, trans


def track(scene, model, rot, trans, frames=4, camera=CAMERA, pitch=0.0, config=None):
    """Postures of ``frames`` frames of the still person in the scene, and the truth."""
    tracker = Tracker(config or Config())
    rng = np.random.default_rng(0)
    mesh = ellipsoid_body(model, rot, trans) + scene
    postures = [tracker.step(measured(tof_cloud(mesh, rng, outliers=0.01, camera=camera,
                                                 pitch=pitch), k / 15, camera))
                for k in range(frames)]
    return postures, true_points(model, rot, trans), tracker


def errors(posture, truth, names=None):
    names = names or list(posture.joints)
    return {n: float(np.linalg.norm(posture.joints[n] - truth[n])) for n in names}


def test_a_person_splitting_a_wall_is_found_not_the_wall():
    """A wall 0.4 m behind the person fills the view left and right of them."""
    wall = box((6.0, 0.05, 2.6), (-3.0, 3.4, 0.0))
    model, rot, trans = person()
    postures, truth, _ = track(floor() + wall, model, rot, trans)
    assert postures[0].initialised
    e = errors(postures[-1], truth)
    print({k: round(v, 3) for k, v in e.items()})
    assert np.linalg.norm(postures[-1].joints["humanoid_root"][:2] - truth["humanoid_root"][:2]) < 0.1
    assert np.mean(list(e.values())) < 0.06


def test_the_wall_alone_gives_no_track():
    wall = box((6.0, 0.05, 2.6), (-3.0, 3.4, 0.0))
    rng = np.random.default_rng(0)
    tracker = Tracker(Config())
    for k in range(3):
        posture = tracker.step(measured(tof_cloud(floor() + wall, rng), k / 15))
        assert not posture.initialised and posture.joints == {}


def test_a_head_above_the_view_is_still_a_person():
    """A tall person (1.9 m) 1.6 m from a sensor 1.2 m high: the view ends at 1.74 m, the head
    is cut. No full-height rule rejects them; the scale is not taken from the cut extent."""
    model, rot, trans = person(scale=1.1, xy=(0.0, 1.6))
    postures, truth, tracker = track(floor(), model, rot, trans, frames=5)
    assert truth["skull_vertex"][2] > CAMERA[2] + 1.6 * 62 / 181  # truly out of view
    assert postures[0].initialised
    assert tracker.model.scale == 1.0
    e = errors(postures[-1], truth, UPPER_BODY)
    print({k: round(v, 3) for k, v in e.items()})
    assert max(e.values()) < 0.12


def test_upper_body_only_at_1_2_m():
    """Sensor 1.4 m high pitched 10 degrees down, person 1.2 m away: the view holds the
    chest, shoulders, arms and neck; the head top and the legs are out of it."""
    camera = np.array([0.0, 0.0, 1.4])
    model, rot, trans = person(xy=(0.0, 1.2))
    postures, truth, _ = track(floor(), model, rot, trans, frames=5, camera=camera,
                               pitch=np.radians(10))
    assert postures[0].initialised
    e = errors(postures[-1], truth, UPPER_BODY)
    print({k: round(v, 3) for k, v in e.items()})
    assert max(e.values()) < 0.12


def test_a_start_with_arms_raised():
    """Arms raised 45 degrees above the horizontal from the first frame on: found at once,
    the wrists within 10 cm by the third frame."""
    model, rot, trans = person(POSTURES["arms_raised"])
    postures, truth, _ = track(floor(), model, rot, trans, frames=3)
    assert postures[0].initialised
    e = errors(postures[2], truth)
    print({k: round(v, 3) for k, v in e.items()})
    assert e["l_wrist"] < 0.1 and e["r_wrist"] < 0.1
    assert np.mean(list(e.values())) < 0.06


def test_a_person_sized_cabinet_beside_the_person():
    """A cabinet of a person's size at the person's distance, 0.6 m to their side."""
    cabinet = box((0.6, 0.45, 1.8), (0.45, 2.8, 0.0))
    model, rot, trans = person(xy=(-0.3, 3.0))
    postures, truth, _ = track(floor() + cabinet, model, rot, trans)
    root = postures[0].joints["humanoid_root"]
    assert np.linalg.norm(root[:2] - truth["humanoid_root"][:2]) < 0.1
    assert np.mean(list(errors(postures[-1], truth).values())) < 0.06


def test_nobody_in_view_gives_no_track():
    """A room with walls, a table and a chair-sized box, nobody in it: no track."""
    table = box((1.0, 0.6, 0.75), (0.3, 2.6, 0.0))
    stool = box((0.4, 0.4, 0.5), (-0.9, 2.4, 0.0))
    walls = box((6.0, 0.05, 2.6), (-3.0, 4.5, 0.0)) + box((0.05, 5.0, 2.6), (-1.6, 0.0, 0.0))
    rng = np.random.default_rng(1)
    tracker = Tracker(Config())
    postures = [tracker.step(measured(tof_cloud(floor() + table + stool + walls, rng), k / 15))
                for k in range(4)]
    assert not any(p.initialised for p in postures)
    assert all(p.joints == {} for p in postures)


@pytest.mark.xfail(strict=True, reason="a person-sized box that never moved cannot be told from a "
                   "person who stood still: where the body points hold no start, the start falls "
                   "back to all points (room planes removed), and the box passes for a person")
def test_nobody_in_front_of_the_background_gives_no_track():
    """With a background model (body points given), a person-sized cabinet that stood there
    all along is background: nobody, no track. (From free points alone one frame cannot tell
    such a box from a person standing still.)"""
    cabinet = box((0.6, 0.45, 1.8), (0.45, 2.8, 0.0))
    rng = np.random.default_rng(1)
    free = tof_cloud(floor() + cabinet, rng)
    noise = free[rng.choice(len(free), 20, replace=False)]  # a few pixels off the background
    posture = Tracker(Config()).step(measured(free, body=noise))
    assert not posture.initialised and posture.joints == {}


def test_body_points_alone_decide_where_the_person_is():
    """With points on the body given (a background model), a person-shaped static thing in
    the free points is no candidate: the start sits on the body points."""
    model, rot, trans = person(xy=(0.6, 3.0))
    rng = np.random.default_rng(0)
    body = tof_cloud(ellipsoid_body(model, rot, trans), rng)
    decoy_model, decoy_rot, decoy_trans = person(xy=(-0.6, 3.0))  # a mannequin: background
    free = tof_cloud(ellipsoid_body(model, rot, trans) + ellipsoid_body(decoy_model, decoy_rot,
                                                                         decoy_trans) + floor(), rng)
    posture = Tracker(Config()).step(measured(free, body=body))
    truth = true_points(model, rot, trans)
    assert np.linalg.norm(posture.joints["humanoid_root"][:2] - truth["humanoid_root"][:2]) < 0.1


@dataclasses.dataclass
class Step:
    measurements: Measurements
    posture: object
    model: BodyModel


def walk_in(frames=34):
    """A person walking in from the left at 0.9 m/s (15 frames/s), 3 m away, facing where
    they go: out of view (x = -1.8 m) for the first frames, half in view, then fully in view
    at x = 0 from frame 30 on."""
    model = BodyModel.from_config(Config().model)
    rng = np.random.default_rng(0)
    out = []
    for k in range(frames):
        x = min(0.0, -1.8 + 0.06 * k)
        rot, trans = posed(model, (x, 3.0), 0.0, {})
        cloud = tof_cloud(ellipsoid_body(model, rot, trans) + floor(), rng, outliers=0.01)
        out.append((measured(cloud, k / 15), true_points(model, rot, trans), x))
    return out


def test_a_walk_in_from_the_side_is_found_and_filled_backwards():
    """No joints while the person is wholly out of view; found while half in view; the
    backward pass reaches at least as early; the root on the person from then on."""
    frames = walk_in()
    tracker = Tracker(Config())
    forward = [Step(m, tracker.step(m), tracker.model) for m, _, _ in frames]
    half_view = 3.0 * 80 / 181  # the view's half width 3 m away
    for step, (_, _, x) in zip(forward, frames):
        if x < -half_view - 0.4:  # wholly out of view: nobody, no joints
            assert not step.posture.initialised
    first_forward = next(i for i, s in enumerate(forward) if s.posture.initialised)
    assert frames[first_forward][2] < -half_view + 0.2  # found while still half out of view

    filled = list(backward_filled(iter(forward), lambda: Tracker(Config()), Config().tracker))
    assert [s.measurements.stamp for s in filled] == [m.stamp for m, _, _ in frames]
    first_filled = next(i for i, s in enumerate(filled) if s.posture.initialised)
    print("first frame tracked forward", first_forward, "with the backward pass", first_filled)
    assert first_filled <= first_forward
    for step, (_, truth, x) in zip(filled, frames):
        if x < -half_view - 0.4:
            assert not step.posture.initialised
        elif step.posture.initialised:
            # the loop lags a walk by up to 0.15 m (the same before this start existed)
            off = np.linalg.norm(step.posture.joints["humanoid_root"][:2] - truth["humanoid_root"][:2])
            assert off < 0.25
    assert all(s.posture.initialised for s in filled[first_forward:])


def test_a_person_who_leaves_is_lost_and_gives_no_joints():
    """Tracked for 4 frames, then the person is gone (the wall behind stays): within
    loss_frames the track ends rather than settling on the room."""
    config = Config()
    wall = box((6.0, 0.05, 2.6), (-3.0, 3.6, 0.0))
    model, rot, trans = person()
    rng = np.random.default_rng(0)
    tracker = Tracker(config)
    with_person = ellipsoid_body(model, rot, trans) + floor() + wall
    postures = [tracker.step(measured(tof_cloud(with_person, rng), k / 15)) for k in range(4)]
    assert all(p.initialised for p in postures)
    empty = [tracker.step(measured(tof_cloud(floor() + wall, rng), (4 + k) / 15))
             for k in range(config.tracker.loss_frames + 2)]
    gone = [p.initialised for p in empty]
    print("initialised after the person left:", gone)
    assert not any(gone[config.tracker.loss_frames - 1:])
    assert all(p.joints == {} for p in empty[config.tracker.loss_frames - 1:])


@pytest.mark.parametrize("facing_deg", [90.0])
def test_a_sideways_start(facing_deg):
    yaw = -np.pi / 2 + np.radians(facing_deg)
    model, rot, trans = person(yaw=yaw)
    postures, truth, tracker = track(floor(), model, rot, trans, frames=3)
    forward = tracker.rotation[0][:, 0]
    # seen from the side, depth does not tell which way they face; the axis it does
    assert abs(np.sin(np.arctan2(forward[1], forward[0]) - yaw)) < np.sin(np.radians(20))
    root = postures[-1].joints["humanoid_root"]
    assert np.linalg.norm(root[:2] - truth["humanoid_root"][:2]) < 0.1


def test_turning_the_model_round_keeps_the_space_it_covers_and_swaps_left_and_right():
    """A leaning model with bent limbs turned round covers the same space to the sampling
    (the cylinders are symmetric), faces the other way, and its left arm is where the right
    one was."""
    model, rot, trans = person(bends={"l_upper_arm": (0.6, 0.3, 0.0), "r_lower_leg": (0.0, -0.8, 0.0)})
    lean = rotation_from_vector((0.3, 0.1, 0.0))
    pivot = trans[0].copy()
    rot, trans = lean @ rot, (trans - pivot) @ lean.T + pivot
    tracker = Tracker(Config())
    tracker.start(Start(model, rot, trans))
    before = true_points(model, tracker.rotation, tracker.translation)
    local, limb, _ = surface_with_normals(model, 0.02)

    def surface():
        return np.einsum("mij,mj->mi", tracker.rotation[limb], local) + tracker.translation[limb]

    covered = surface()
    tracker._turn_round()
    after = true_points(model, tracker.rotation, tracker.translation)
    assert np.max(cKDTree(covered).query(surface())[0]) < 0.02
    assert np.dot(tracker.rotation[0][:, 0], rot[0][:, 0]) < -0.99  # faces the other way
    for left, right in (("l_wrist", "r_wrist"), ("l_knee", "r_knee"), ("l_shoulder", "r_shoulder")):
        assert np.linalg.norm(after[left] - before[right]) < 1e-9
        assert np.linalg.norm(after[right] - before[left]) < 1e-9


def test_a_model_facing_away_from_a_walk_toward_the_robot_is_turned_round():
    """Depth does not tell front from back: a model started facing away from a person who
    walks toward the robot at 1 m/s is turned round by the walking direction within a second,
    and its left and right joints are then on the person's left and right."""
    config = Config()
    model = BodyModel.from_config(config.model)
    rng = np.random.default_rng(0)
    tracker = Tracker(config)
    facing = -np.pi / 2  # toward the robot at the origin
    for k in range(24):
        y = 4.0 - k / 15
        rot, trans = posed(model, (0.0, y), facing, {})
        truth = true_points(model, rot, trans)
        if k == 0:
            away_rot, away_trans = posed(model, (0.0, y), facing + np.pi, {})
            tracker.start(Start(model, away_rot, away_trans))
        posture = tracker.step(measured(tof_cloud(ellipsoid_body(model, rot, trans) + floor(),
                                                  rng, outliers=0.01), k / 15))
    forward = tracker.rotation[0][:, 0]
    assert np.cos(np.arctan2(forward[1], forward[0]) - facing) > np.cos(np.radians(30))
    for name in ("l_shoulder", "r_shoulder", "l_hip", "r_hip"):
        assert np.linalg.norm(posture.joints[name] - truth[name]) < 0.1, name



@pytest.mark.parametrize("scale", [1.0, 1.1])
def test_legs_below_the_view_stay_on_the_floor_under_the_person(scale):
    """Upper body only at 1.2 m for 20 frames, the person as tall as the model or 10 % taller
    (the model, not rescaled from a cut view, rises to their shoulders): the unseen legs are
    held on the floor below the hips, not left hanging or drifting, so the ankles stay within
    12 cm of the truth."""
    camera = np.array([0.0, 0.0, 1.4])
    model, rot, trans = person(xy=(0.0, 1.2), scale=scale)
    postures, truth, _ = track(floor(), model, rot, trans, frames=20, camera=camera,
                               pitch=np.radians(10))
    e = errors(postures[-1], truth, ["l_ankle", "r_ankle", "l_knee", "r_knee"])
    print({k: round(v, 3) for k, v in e.items()})
    assert e["l_ankle"] < 0.12 and e["r_ankle"] < 0.12


def test_a_second_person_elsewhere_does_not_lose_the_first():
    """Both people are in front of the background (body points), the second one nearer the
    sensor and larger in the image: the whole-body check judges the model by the body points
    where it is, so the track of the first person holds for more than loss_frames. (With
    ``nearer_person`` the nearer one takes the track over, as the start would choose them:
    test_tracker_walk.)"""
    config = Config()
    config.tracker.nearer_person = False
    model, rot, trans = person(xy=(-0.5, 3.0))
    other, other_rot, other_trans = person(xy=(0.6, 2.0))
    rng = np.random.default_rng(0)
    tracker = Tracker(config)
    tracker.start(Start(model, rot, trans))
    scene = ellipsoid_body(model, rot, trans) + ellipsoid_body(other, other_rot, other_trans)
    truth = true_points(model, rot, trans)
    for k in range(config.tracker.loss_frames + 4):
        body = tof_cloud(scene, rng)
        posture = tracker.step(measured(tof_cloud(scene + floor(), rng), k / 15, body=body))
        assert posture.initialised, k
    assert np.linalg.norm(posture.joints["humanoid_root"][:2] - truth["humanoid_root"][:2]) < 0.1


def test_noisy_stereo_points_do_not_hide_a_far_person():
    """A person 4.5 m away: ToF points (2.5 cm noise) and as many stereo points 20 cm off
    along their rays (stereo depth error grows with the square of the distance), both on the
    body, each weighted by its sensor's error model. Judged by each point's error, the start is
    found on the person; with the stereo points weighing as much as the ToF ones (no error
    model), the model on the person explains a fifth of them less."""
    model, rot, trans = person(xy=(0.0, 4.5))
    rng = np.random.default_rng(0)
    mesh = ellipsoid_body(model, rot, trans)
    tof = tof_cloud(mesh, rng, noise=0.025)
    rays = tof_cloud(mesh, rng, noise=0.0) - CAMERA
    stereo = CAMERA + rays * (1.0 + rng.normal(0.0, 0.3, (len(rays), 1))
                              / np.linalg.norm(rays, axis=1, keepdims=True))
    sigma = Config().tracker.point_sigma_m
    free = tof_cloud(mesh + floor(), rng, noise=0.025)

    def measure(stereo_sigma):
        return Measurements(
            free=[FreePoints.make(free, (sigma / 0.025) ** 2, source="tof")],
            body=[BodyPoints.make(tof, (sigma / 0.025) ** 2, source="tof"),
                  BodyPoints.make(stereo, (sigma / stereo_sigma) ** 2, source="stereo")],
            viewpoints={"tof": CAMERA.copy(), "stereo": CAMERA.copy()})

    truth = true_points(model, rot, trans)
    config = Config().tracker
    config.init_tof_only = False  # the stereo points are searched too, as without a ToF
    start = find_start(measure(0.3), config, model)
    unweighted = find_start(measure(0.025), config, model)
    print("explained", start.evidence.explained, "without the error model",
          unweighted and unweighted.evidence.explained)
    assert np.linalg.norm(start.translation[0][:2] - truth["humanoid_root"][:2]) < 0.15
    assert start.evidence.explained > 0.95
    assert unweighted is None or unweighted.evidence.explained < 0.85


def test_arms_raised_above_the_view_stay_raised():
    """Arms straight up, 1.2 m from a sensor 1.2 m high pitched 20 degrees down: the view ends
    at the sensor's height there, shoulders and arms are above it. Lost (no data), the arms are
    not put back down in the rest posture, where the sensor sees the wall through them: the
    wrists stay within 15 cm of the truth."""
    up = {"l_upper_arm": (2.9, 0.0, 0.0), "r_upper_arm": (-2.9, 0.0, 0.0)}
    model, rot, trans = person(up, xy=(0.0, 1.2))
    wall = box((6.0, 0.05, 2.6), (-3.0, 2.5, 0.0))
    truth = true_points(model, rot, trans)
    config = Config()
    tracker = Tracker(config)
    tracker.start(Start(model, rot, trans))
    rng = np.random.default_rng(0)
    mesh = ellipsoid_body(model, rot, trans) + floor() + wall
    for k in range(config.tracker.lost_frames + 5):
        cloud = tof_cloud(mesh, rng, pitch=np.radians(20))
        assert cloud[:, 2].max() < truth["l_shoulder"][2]  # the arms are out of view
        posture = tracker.step(measured(cloud, k / 15))
    lost = [n for n, f in posture.fits.items() if f.lost]
    e = errors(posture, truth, ["l_wrist", "r_wrist", "l_elbow", "r_elbow"])
    print({k: round(v, 3) for k, v in e.items()}, lost)
    assert "l_upper_arm" in lost and "r_upper_arm" in lost
    assert max(e.values()) < 0.15


def test_of_two_people_the_start_is_on_the_one_nearer_the_robot():
    """A person 2.5 m away in mid-step and a second one standing at rest 4.5 m away to the
    side, both in front of the background: the second explains the rest-posture hypotheses
    better, but the person meeting the robot is the nearer one."""
    model, rot, trans = person(POSTURES["step"], xy=(0.4, 2.5))
    other, other_rot, other_trans = person(xy=(-1.2, 4.5))
    rng = np.random.default_rng(0)
    scene = ellipsoid_body(model, rot, trans) + ellipsoid_body(other, other_rot, other_trans)
    m = measured(tof_cloud(scene + floor(), rng), body=tof_cloud(scene, rng))
    start = find_start(m, Config().tracker, model)
    truth = true_points(model, rot, trans)
    assert np.linalg.norm(start.translation[0][:2] - truth["humanoid_root"][:2]) < 0.15


def test_the_top_of_a_candidate_does_not_sink_with_its_number_of_points():
    """A crown of points on a 1 cm pixel grid above a body of 2 000 or 50 000 points: the top
    is the crown's, within a row, however many points lie below (a percentile of the whole
    candidate sank by several rows, and with it the scale of every start)."""
    from voodoo_cli.tracker.initialise import candidate_top

    x, z = np.meshgrid(np.arange(-0.09, 0.0901, 0.01), np.arange(-0.09, 0.0001, 0.01))
    on_head = x ** 2 + z ** 2 <= 0.09 ** 2
    crown = np.stack([x[on_head], np.zeros(on_head.sum()), 1.80 + z[on_head]], axis=1)
    rng = np.random.default_rng(0)
    for n_body in (2_000, 50_000):
        body = rng.uniform([-0.2, 0.0, 0.1], [0.2, 0.1, 1.6], (n_body, 3))
        cluster = np.concatenate([crown, body])
        assert 1.79 <= candidate_top(cluster, Config().tracker.init_top_points) <= 1.80
    # one stray point above the head does not lift it
    stray = np.concatenate([cluster, [[0.0, 0.0, 2.2]]])
    assert candidate_top(stray, Config().tracker.init_top_points) <= 1.80


def test_a_tall_persons_start_scale_puts_the_model_top_on_their_crown():
    """A person 1.1 times the model's size (1.88 m) at 3 m, seen at 320 x 248: the started
    model's standing height is the height of the person's crown within 1.5 cm."""
    model, rot, trans = person(scale=1.1)
    mesh = ellipsoid_body(model, rot, trans) + background()  # the wall: space seen past the crown
    crown = float(np.asarray(ellipsoid_body(model, rot, trans).vertices)[:, 2].max())
    config = Config()
    config.tracker.body_size.enabled = False  # the start's scale alone
    tracker = Tracker(config)
    cloud = tof_cloud(mesh, np.random.default_rng(0), noise=0.005, resolution=2.0)
    assert tracker.step(measured(cloud)).initialised
    print(f"model height {tracker.model.height():.3f} m, crown {crown:.3f} m")
    assert abs(tracker.model.height() - crown) < 0.015


def test_facing_away_is_judged_on_the_refined_start():
    """The away penalty follows the torso's refined facing, not the hypothesis it came from:
    a start refined from sideways on to facing away pays it, one facing the sensor does not."""
    from voodoo_cli.tracker.evidence import RangeImage
    from voodoo_cli.tracker.initialise import away_penalty

    config = Config().tracker
    view = RangeImage.of(np.array([[0.0, 3.0, 1.0]]), CAMERA, config.view_bin)
    cluster = np.array([[0.0, 3.0, 1.0], [0.1, 3.1, 1.5]])
    to_sensor = -np.pi / 2  # the person at y = 3 faces -y, toward the sensor at the origin
    for turned_deg, pays in ((0.0, False), (80.0, False), (100.0, True), (180.0, True),
                             (-100.0, True)):
        rotation = rotation_from_vector((0.0, 0.0, to_sensor + np.radians(turned_deg)))
        penalty = away_penalty(rotation, cluster, [view], config)
        assert penalty == (config.init_away_penalty if pays else 0.0), turned_deg


def test_stereo_clutter_beyond_the_tofs_view_does_not_move_the_start():
    """A person 1.2 m away with the arms raised above the ToF's view (sensor 1.2 m high,
    pitched 20 degrees down), shelves beside them at shoulder height that only the stereo view
    (level, 20 cm above the ToF) sees: the start is searched in the ToF's points and judged on
    them alone, so it is the start of the ToF alone, its root on the person's. Judged on the
    stereo view too, where nothing tells the person from the room, the start sank 18 cm with
    the arms hanging."""
    up = {"l_upper_arm": (2.9, 0.0, 0.0), "r_upper_arm": (-2.9, 0.0, 0.0)}
    model, rot, trans = person(up, xy=(0.0, 1.2))
    wall = box((6.0, 0.05, 2.6), (-3.0, 2.5, 0.0))
    shelves = box((0.4, 0.4, 0.5), (0.45, 1.0, 1.15)) + box((0.4, 0.4, 0.5), (-0.85, 1.0, 1.15))
    rng = np.random.default_rng(0)
    room = floor() + wall + shelves
    tof = tof_cloud(ellipsoid_body(model, rot, trans) + room, rng, pitch=np.radians(20))
    stereo_camera = CAMERA + [0.0, 0.0, 0.2]
    stereo = tof_cloud(ellipsoid_body(model, rot, trans) + room, rng, noise=0.02,
                       camera=stereo_camera)
    assert tof[:, 2].max() < 1.2 and (stereo[:, 2] > 1.3).sum() > 500  # the views differ
    alone = measured(tof)
    both = dataclasses.replace(alone, free=[*alone.free, FreePoints.make(stereo, source="stereo")],
                               viewpoints={**alone.viewpoints, "stereo": stereo_camera})
    config = Config().tracker
    start, reference = find_start(both, config, model), find_start(alone, config, model)
    assert start is not None and reference is not None
    np.testing.assert_array_equal(start.rotation, reference.rotation)
    np.testing.assert_array_equal(start.translation, reference.translation)
    assert np.linalg.norm(start.translation[0] - trans[0]) < 0.05  # the torso on the person's
