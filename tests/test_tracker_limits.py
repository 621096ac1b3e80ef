"""Joint limits as artificial correspondences: a limb past its range is pulled back into it."""

import dataclasses

import numpy as np
import pytest
from test_tracker_scene import background, ellipsoid_body, tof_cloud

from voodoo_cli.config import Config
from voodoo_cli.tracker.config import SHOULDER_TWIST
from voodoo_cli.tracker.joints import Bands
from voodoo_cli.tracker.measurements import FreePoints, Measurements
from voodoo_cli.tracker.model import BodyModel, rotation_from_vector
from voodoo_cli.tracker.tracker import Tracker

YAW = -np.pi / 2  # facing the robot at the origin from (0, 3)


def turned(model, rot, trans, limb, world_axis, angle):
    """Poses with ``limb`` and everything below it turned by ``angle`` about ``world_axis``
    through the limb's origin (its joint point)."""
    rot, trans = rot.copy(), trans.copy()
    turn = rotation_from_vector(np.asarray(world_axis) * angle)
    centre = trans[model.index[limb]].copy()
    below = {limb}
    for i, name in enumerate(model.names):
        if model.limbs[i].parent in below:
            below.add(name)
    for name in below:
        i = model.index[name]
        rot[i] = turn @ rot[i]
        trans[i] = turn @ (trans[i] - centre) + centre
    return rot, trans


def elbow_angle(model, rot, side="l"):
    """The elbow's turn about its hinge axis from rest (+: flexion), radians."""
    upper, lower = model.index[f"{side}_upper_arm"], model.index[f"{side}_lower_arm"]
    z = (rot[upper] @ model.placement_rotation[lower]).T @ rot[lower][:, 2]
    return float(np.arctan2(z[0], z[2]))


def test_limit_turns_are_zero_inside_and_the_excess_outside():
    model = BodyModel.from_config(Config().model)
    bands = Bands.of(model)
    rot, trans = model.standing_poses((0.0, 3.0), YAW)
    assert np.all(bands.limit_turns(rot, trans) == 0.0)  # the rest posture is within every range
    lower = model.index["l_lower_arm"]
    hinge = rot[lower] @ np.array([0.0, 1.0, 0.0])
    names = [bands.names[j] for j in bands.limit_joint]
    elbow = names.index("l_elbow")
    for angle, excess in [(0.8, 0.0), (2.5, 0.0), (-0.5, 0.5 - 0.09), (2.9, 2.62 - 2.9)]:
        r, t = turned(model, rot, trans, "l_lower_arm", hinge, angle)
        assert elbow_angle(model, r) == pytest.approx(angle, abs=0.05)
        turn = bands.limit_turns(r, t)
        assert np.dot(turn[elbow], hinge) == pytest.approx(excess, abs=0.03), angle
        # the pulled points, turned back, are where the limit allows
        r2, _ = turned(model, r, t, "l_lower_arm", hinge, float(np.dot(turn[elbow], hinge)))
        assert elbow_angle(model, r2) == pytest.approx(np.clip(angle, -0.09, 2.62), abs=0.03)
    # the left upper arm swung inwards through the torso: 45 deg past vertical towards the
    # person's right is outside the shoulder's cone, and is turned back out by the excess
    forward = rot[0][:, 0]
    shoulder = names.index("l_shoulder")
    r, t = turned(model, rot, trans, "l_upper_arm", forward, -0.1 - np.radians(60))
    z = r[model.index["l_upper_arm"]][:, 2]  # the arm's direction in world
    cone = rot[0] @ np.array([0.5, 0.866, 0.0])
    outside = np.arccos(np.dot(z, cone)) - 2.0
    assert outside > 0.1
    turn = bands.limit_turns(r, t)[shoulder]
    assert np.linalg.norm(turn) == pytest.approx(outside, abs=1e-3)
    assert np.dot(turn, forward) > 0  # back out to the left
    back = rotation_from_vector(turn) @ z
    assert np.arccos(np.dot(back, cone)) == pytest.approx(2.0, abs=1e-3)  # onto the cone


def _tracker(limits: bool) -> Tracker:
    config = Config()
    config.tracker.initialisation = "config"
    config.tracker.start_position = (0.0, 3.0)
    config.tracker.start_yaw = YAW
    if not limits:
        config.model.joints = [dataclasses.replace(j, flexion=None, cone_angle=None)
                               for j in config.model.joints]
    return Tracker(config)


def _follow(tracker, person, poses, start=0):
    for k, (rot, trans) in enumerate(poses, start=start):
        mesh = ellipsoid_body(person, rot, trans) + background()
        cloud = tof_cloud(mesh, np.random.default_rng(k), outliers=0.0)
        tracker.step(Measurements(stamp=k / 20, free=[FreePoints.make(cloud)]))
    return tracker


def test_an_elbow_driven_backwards_by_bad_data_stays_within_its_limit():
    person = BodyModel.from_config(Config().model)
    rot, trans = person.standing_poses((0.0, 3.0), YAW)
    hinge = rot[person.index["l_lower_arm"]] @ np.array([0.0, 1.0, 0.0])
    # bad measurements: the straight left forearm seen bending backwards, 35 deg in 8 frames
    bad = [turned(person, rot, trans, "l_lower_arm", hinge, a)
           for a in np.concatenate([np.linspace(0.0, -0.6, 8), np.full(6, -0.6)])]
    angles = {}
    for limits in (True, False):
        tracker = _follow(_tracker(limits), person, bad)
        angles[limits] = elbow_angle(tracker.model, tracker.rotation)
    print("elbow angle after the bad data, with and without limits (rad):", angles)
    # without limits the elbow follows the bad data backwards; with them it stays in its range
    assert angles[False] < -0.4
    assert angles[True] > -0.09 - 0.08


def test_a_bent_elbow_is_followed_as_before():
    """Within the range the limits pull nothing: a forearm raised forwards is followed."""
    person = BodyModel.from_config(Config().model)
    rot, trans = person.standing_poses((0.0, 3.0), YAW)
    hinge = rot[person.index["l_lower_arm"]] @ np.array([0.0, 1.0, 0.0])
    raised = [turned(person, rot, trans, "l_lower_arm", hinge, a) for a in np.linspace(0, 1.2, 12)]
    tracker = _follow(_tracker(True), person, raised + raised[-1:] * 3)
    assert elbow_angle(tracker.model, tracker.rotation) == pytest.approx(1.2, abs=0.1)


def twisted(model, rot, trans, limb, angle):
    """Poses with ``limb`` (and what hangs on it) turned by ``angle`` about its own axis."""
    axis = rot[model.index[limb]][:, 2]
    return turned(model, rot, trans, limb, axis, angle)


def twist_limited_model() -> BodyModel:
    """The default model with the shoulders' twist limit set (it is off by default)."""
    config = Config().model
    for joint in config.joints:
        if joint.name.endswith("_shoulder"):
            joint.twist = SHOULDER_TWIST
    return BodyModel.from_config(config)


def test_no_twist_limit_by_default():
    assert len(Bands.of(BodyModel.from_config(Config().model)).twist_child) == 0


def test_twist_excess_is_zero_inside_and_the_excess_outside():
    model = twist_limited_model()
    bands = Bands.of(model)
    rot, trans = model.standing_poses((0.0, 0.0), YAW)
    arms = [model.names[i] for i in bands.twist_child]
    assert sorted(arms) == ["l_upper_arm", "r_upper_arm"]
    assert np.all(bands.twist_excess(rot) == 0.0)
    for angle in (-1.2, 0.8, 1.5):  # within 90 degrees either way
        r, t = twisted(model, rot, trans, "l_upper_arm", angle)
        assert np.all(np.abs(bands.twist_excess(r)) < 1e-9)
    for angle in (2.5, -2.0):  # past it: the excess back to the range's end
        r, t = twisted(model, rot, trans, "l_upper_arm", angle)
        excess = bands.twist_excess(r)[arms.index("l_upper_arm")]
        assert excess == pytest.approx(np.sign(angle) * 1.5708 - angle, abs=1e-6)
    # the same turn after the arm swung out (about an axis across it: no twist of its own)
    arm_axis = rot[model.index["l_upper_arm"]][:, 2]
    across = np.cross(arm_axis, [1.0, 1.0, 0.3])
    swung, t = turned(model, rot, trans, "l_upper_arm", across / np.linalg.norm(across), 1.3)
    assert np.all(np.abs(bands.twist_excess(swung)) < 1e-9)
    r, t = twisted(model, swung, t, "l_upper_arm", 2.5)
    assert bands.twist_excess(r)[arms.index("l_upper_arm")] == pytest.approx(1.5708 - 2.5, abs=1e-6)
    # raised straight up the split is singular: no pull
    up, t = turned(model, rot, trans, "l_upper_arm", rot[0][:, 0], -3.0)
    r, t = twisted(model, up, t, "l_upper_arm", 2.5)
    assert bands.twist_excess(r)[arms.index("l_upper_arm")] == 0.0


def test_the_twist_limit_turns_the_arm_back_and_the_kernel_agrees():
    """The twist points' targets turn a twisted arm back to its range: the targets are the
    points of the arm twisted to the range's end; the kernel gives the numpy targets."""
    model = twist_limited_model()
    bands = Bands.of(model)
    rot, trans = model.standing_poses((0.0, 0.0), YAW)
    r, t = twisted(model, rot, trans, "r_upper_arm", -2.6)
    r, t = np.ascontiguousarray(r), np.ascontiguousarray(t)
    data, weight = bands.targets(r, t)
    kdata, kweight = bands.targets_compiled(r, t)
    np.testing.assert_allclose(kdata, data, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(kweight, weight)
    n = 2 * len(bands.twist_child)
    twist_data, twist_weight = data[-n:], weight[-n:]
    arm = list(bands.twist_child).index(model.index["r_upper_arm"])
    assert np.all(twist_weight[2 * arm:2 * arm + 2] > 0)
    assert np.all(np.delete(twist_weight, [2 * arm, 2 * arm + 1]) == 0)
    back, bt = twisted(model, rot, trans, "r_upper_arm", -1.5708)
    i = model.index["r_upper_arm"]
    expected = bands.twist_points[arm] @ back[i].T + bt[i]
    np.testing.assert_allclose(twist_data[2 * arm:2 * arm + 2], expected, atol=1e-4)
    # the model side: those points on that arm
    points, limbs = bands.model_side()
    assert np.all(limbs[-n:][2 * arm:2 * arm + 2] == i)
    np.testing.assert_array_equal(points[-n:][2 * arm:2 * arm + 2], bands.twist_points[arm])
