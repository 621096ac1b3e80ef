"""The motion library: every movement for every subject is a plausible, consistent human motion."""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import pytest

from voodoo_cli.errors import VoodooError
from voodoo_cli.motion.motion import SEGMENTS, Motion, mirrored, rot_x, rot_z
from voodoo_cli.motion.movements import MOVEMENTS, default_mocap_dir, make_motion, mocap_clips
from voodoo_cli.motion.subjects import HEEL_FRACTION, make_subjects
from voodoo_cli.skeleton import BONES, JOINT_INDEX as J, JOINT_NAMES

SUBJECTS = make_subjects()
LIMB_CHILDREN = {"l_elbow", "l_wrist", "r_elbow", "r_wrist", "l_knee", "l_ankle", "r_knee",
                 "r_ankle"}
UP_CHILDREN = {"vc7", "skullbase", "skull_vertex"}
MOCAP = default_mocap_dir()


@lru_cache(maxsize=None)
def motion(movement: str, subject: int, seed: int = 0) -> Motion:
    return make_motion(movement, SUBJECTS[subject], seed=seed)


def angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    a = a / np.linalg.norm(a, axis=-1, keepdims=True)
    b = b / np.linalg.norm(b, axis=-1, keepdims=True)
    return np.degrees(np.arccos(np.clip(np.sum(a * b, axis=-1), -1.0, 1.0)))


def check_plausible(m: Motion, subject_index: int) -> None:
    """The invariants every motion of the library keeps."""
    subject = SUBJECTS[subject_index]
    joints, orient = m.joints, m.orientations
    assert joints.shape == (int(round(12.0 * 20.0)), 16, 3)
    assert orient.shape == joints.shape[:2] + (3, 3)
    assert np.isfinite(joints).all() and np.isfinite(orient).all()
    # Proper rotations.
    np.testing.assert_allclose(np.swapaxes(orient, -1, -2) @ orient,
                               np.broadcast_to(np.eye(3), orient.shape), atol=1e-9)
    assert np.all(np.linalg.det(orient) > 0.999)
    lengths = subject.bone_lengths()
    for parent, child in BONES:
        bone = joints[:, J[child]] - joints[:, J[parent]]
        np.testing.assert_allclose(np.linalg.norm(bone, axis=1), lengths[child], atol=1e-3)
        if child in LIMB_CHILDREN:
            assert angle_deg(bone, -orient[:, J[parent], :, 2]).max() < 3.0, (parent, child)
        if child in UP_CHILDREN:
            assert angle_deg(bone, orient[:, J[parent], :, 2]).max() < 3.0, (parent, child)
    # The head moves as one segment.
    np.testing.assert_allclose(orient[:, J["skull_vertex"]], orient[:, J["skullbase"]])
    # Feet on, not in, the floor.
    ankles = joints[:, [J["l_ankle"], J["r_ankle"]], 2]
    assert ankles.min() > subject.ankle_height_m - 0.02
    # ... nor the heels or toe tips of the feet (foot convention of motion.py and subjects.py).
    for ankle in ("l_ankle", "r_ankle"):
        for along in (-HEEL_FRACTION, 1.0 - HEEL_FRACTION):
            offset = np.array([along * subject.foot_length_m, 0.0, -subject.ankle_height_m])
            sole = joints[:, J[ankle]] + orient[:, J[ankle]] @ offset
            assert sole[:, 2].min() > -0.02
    # Some foot always near the floor (nobody floats), nothing faster than a human can move.
    assert ankles.min(axis=1).max() < subject.ankle_height_m + 0.03
    speed = np.linalg.norm(np.diff(joints, axis=0), axis=2) * m.fps
    assert speed.max() < 8.0
    # Starts above the origin facing +x.
    assert np.linalg.norm(joints[0, J["humanoid_root"], :2]) < 0.02
    facing = orient[0, J["humanoid_root"], :, 0] * [1.0, 1.0, 0.0]
    assert angle_deg(facing, np.array([1.0, 0, 0])) < 10.0
    # Joints bend the human way: elbows forwards (forearm towards +x of the upper arm) and
    # knees backwards, within their range.
    for side in "lr":
        forearm = joints[:, J[f"{side}_wrist"]] - joints[:, J[f"{side}_elbow"]]
        upper = orient[:, J[f"{side}_shoulder"]]
        assert np.all(np.einsum("ti,ti->t", forearm, upper[:, :, 0]) > -0.02)
        assert angle_deg(forearm, -upper[:, :, 2]).max() < 155.0
        shin = joints[:, J[f"{side}_ankle"]] - joints[:, J[f"{side}_knee"]]
        thigh = orient[:, J[f"{side}_hip"]]
        assert np.all(np.einsum("ti,ti->t", shin, thigh[:, :, 0]) < 0.02)
        assert angle_deg(shin, -thigh[:, :, 2]).max() < 150.0
        # The foot stays within the ankle's range of the shin, the toes ahead of the heel.
        assert rotation_angle_deg(orient[:, J[f"{side}_knee"]],
                                  orient[:, J[f"{side}_ankle"]]).max() < 90.0
    # Neck and head turn and nod within their range.
    assert rotation_angle_deg(orient[:, J["humanoid_root"]], orient[:, J["vc7"]]).max() < 60.0
    assert rotation_angle_deg(orient[:, J["vc7"]], orient[:, J["skullbase"]]).max() < 60.0


def rotation_angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(T,) angle of the rotation between frames a and b (T, 3, 3)."""
    rel = np.swapaxes(a, -1, -2) @ b
    return np.degrees(np.arccos(np.clip((np.trace(rel, axis1=1, axis2=2) - 1) / 2, -1, 1)))


@pytest.mark.parametrize("movement", MOVEMENTS)
def test_every_procedural_movement_for_every_subject_is_plausible(movement):
    for s in range(len(SUBJECTS)):
        check_plausible(motion(movement, s), s)


@pytest.mark.skipif(MOCAP is None, reason="shared mocap data not present")
@pytest.mark.parametrize("movement", [m for m in MOVEMENTS if mocap_clips(m, MOCAP)])
def test_mocap_movements_are_plausible_too(movement):
    for s, seed in ((0, 1), (5, 3), (9, 5), (2, 7)):
        m = motion(movement, s, seed)
        check_plausible(m, s)


def test_movement_catalogue():
    assert len(MOVEMENTS) == 10 and len(set(MOVEMENTS)) == 10
    assert {"point", "walk", "wave", "shake_hands", "bow", "clap", "sit_down"} <= set(MOVEMENTS)
    assert SEGMENTS == JOINT_NAMES
    with pytest.raises(VoodooError, match="unknown movement"):
        make_motion("dance", SUBJECTS[0])


@pytest.mark.parametrize("seed", [0, 1])
@pytest.mark.parametrize("movement", MOVEMENTS)
def test_movements_start_and_end_in_a_neutral_stance(movement, seed):
    m = motion(movement, 4, seed)
    rest = int(0.5 * m.fps)
    for frames in (slice(0, rest), slice(-rest // 2, None)):
        orient = m.orientations[frames]
        torso = orient[:, J["humanoid_root"]]
        # Every segment close to the torso's orientation, standing upright.
        for name in SEGMENTS:
            assert rotation_angle_deg(torso, orient[:, J[name]]).max() < 12.0, name
        assert angle_deg(torso[:, :, 2], np.array([0.0, 0, 1])).max() < 5.0
    speed = np.linalg.norm(np.diff(m.joints[: rest + 1], axis=0), axis=2) * m.fps
    assert speed.max() < 0.3


@pytest.mark.parametrize("movement", ["wave", "walk", "bow"])
def test_deterministic_by_seed_and_seeds_differ(movement):
    a = make_motion(movement, SUBJECTS[2], seed=4)
    b = make_motion(movement, SUBJECTS[2], seed=4)
    c = make_motion(movement, SUBJECTS[2], seed=6)
    np.testing.assert_array_equal(a.joints, b.joints)
    np.testing.assert_array_equal(a.orientations, b.orientations)
    assert np.abs(a.joints - c.joints).max() > 0.05


def test_duration_and_frame_rate_are_honoured():
    m = make_motion("clap", SUBJECTS[1], duration_s=5.0, fps=30.0)
    assert m.joints.shape[0] == 150 and m.fps == 30.0
    assert m.duration == pytest.approx(5.0)
    with pytest.raises(VoodooError):
        make_motion("clap", SUBJECTS[1], duration_s=0.0)


@pytest.mark.parametrize("duration", [0.5, 3.0, 30.0])
def test_short_and_long_motions_stay_plausible(duration):
    for movement in MOVEMENTS:
        for seed in (0, 1):
            m = make_motion(movement, SUBJECTS[8], seed=seed, duration_s=duration, fps=15.0)
            assert m.joints.shape == (round(duration * 15.0), 16, 3)
            assert np.isfinite(m.joints).all()
            speed = np.linalg.norm(np.diff(m.joints, axis=0), axis=2) * m.fps
            assert speed.max() < 8.0
            assert np.abs(m.joints[:, J["humanoid_root"], :2]).max() < 1.5


@pytest.mark.parametrize("subject", [0, 9])
def test_wave_raises_a_hand_above_the_shoulder(subject):
    m = motion("wave", subject)
    above = np.maximum(
        m.joints[:, J["l_wrist"], 2] - m.joints[:, J["l_shoulder"], 2],
        m.joints[:, J["r_wrist"], 2] - m.joints[:, J["r_shoulder"], 2])
    assert above.max() > 0.1
    # ... and moves it side to side (waving), not only up.
    wrist = J["l_wrist"] if (m.joints[:, J["l_wrist"], 2] - m.joints[:, J["l_shoulder"], 2]).max() \
        > 0.1 else J["r_wrist"]
    raised = above > 0.1
    assert np.ptp(m.joints[raised, wrist, 1]) > 0.1


def test_bow_bends_the_torso_more_than_30_degrees():
    for s in (0, 5, 9):
        m = motion("bow", s)
        tilt = angle_deg(m.orientations[:, J["humanoid_root"], :, 2], np.array([0.0, 0, 1]))
        assert tilt.max() > 30.0
        # Forwards: the neck base moves in front of the pelvis.
        ahead = m.joints[:, J["vc7"], 0] - m.joints[:, J["humanoid_root"], 0]
        assert ahead.max() > 0.2


def test_sit_down_lowers_the_pelvis_onto_a_chair():
    for s in (0, 9):
        m = motion("sit_down", s)
        pelvis = m.joints[:, J["humanoid_root"], 2]
        assert pelvis[0] - pelvis.min() > 0.25
        chair = m.props["chair"]
        assert chair.shape == (4, 4)
        np.testing.assert_allclose(chair[:3, :3] @ chair[:3, :3].T, np.eye(3), atol=1e-12)
        seated = np.argmin(pelvis)
        # The seat is below the pelvis at its lowest, at a chair's height, and the person
        # stands up again.
        assert 0.0 < pelvis[seated] - chair[2, 3] < 0.15
        assert 0.3 < chair[2, 3] < 0.6
        assert np.linalg.norm(m.joints[seated, J["humanoid_root"], :2] - chair[:2, 3]) < 0.2
        assert pelvis[-1] > pelvis[0] - 0.02


def test_clap_brings_the_wrists_together():
    for s in (0, 9):
        m = motion("clap", s)
        gap = np.linalg.norm(m.joints[:, J["l_wrist"]] - m.joints[:, J["r_wrist"]], axis=1)
        assert gap.min() < 0.1
        # Repeatedly: several separate claps.
        closed = gap < 0.1
        assert np.sum(closed[1:] & ~closed[:-1]) >= 3


def test_walk_moves_the_root_and_stays_in_the_room():
    for s in (0, 9):
        m = motion("walk", s)
        root = m.joints[:, J["humanoid_root"], :2]
        path = np.sum(np.linalg.norm(np.diff(root, axis=0), axis=1))
        assert path > 3.0 and np.ptp(root[:, 0]) > 1.0
        assert np.abs(root).max() < 1.5
        # Facing where it goes: forward of the torso along the velocity while walking.
        velocity = np.gradient(root, axis=0)
        moving = np.linalg.norm(velocity, axis=1) * m.fps > 0.5
        forward = m.orientations[moving, J["humanoid_root"], :2, 0]
        assert np.mean(angle_deg(forward, velocity[moving]) < 30) > 0.9
        # Feet planted in stance: each ankle spends time standing still on the floor.
        for ankle in ("l_ankle", "r_ankle"):
            still = np.linalg.norm(np.diff(m.joints[:, J[ankle]], axis=0), axis=1) * m.fps < 0.05
            assert still[moving[1:]].mean() > 0.3


def test_point_holds_the_arm_out_straight():
    m = motion("point", 3)
    reach = np.maximum(
        np.linalg.norm(m.joints[:, J["l_wrist"]] - m.joints[:, J["l_shoulder"]], axis=1),
        np.linalg.norm(m.joints[:, J["r_wrist"]] - m.joints[:, J["r_shoulder"]], axis=1))
    wrist_height = np.maximum(m.joints[:, J["l_wrist"], 2], m.joints[:, J["r_wrist"], 2])
    arm = sum(SUBJECTS[3].bone_lengths()[n] for n in ("l_elbow", "l_wrist"))
    out = (reach > 0.97 * arm) & (wrist_height > m.joints[:, J["humanoid_root"], 2] + 0.2)
    # Held for a while at least once (longest run of such frames over 0.8 s).
    edges = np.flatnonzero(np.diff(np.r_[0, out.astype(int), 0]))
    assert (edges[1::2] - edges[::2]).max() > 0.8 * m.fps


def test_raise_arms_lifts_both_hands_over_the_head_on_their_own_sides():
    for s in (0, 7):
        for seed in (0, 2, 4):
            m = motion("raise_arms", s, seed)
            top = m.joints[:, J["skull_vertex"], 2]
            above = ((m.joints[:, J["l_wrist"], 2] > top)
                     & (m.joints[:, J["r_wrist"], 2] > top))
            assert above.any()
            torso = m.orientations[:, J["humanoid_root"]]
            for wrist, side in (("l_wrist", 1.0), ("r_wrist", -1.0)):
                rel = np.einsum("tji,tj->ti", torso, m.joints[:, J[wrist]] - m.joints[:, J["vc7"]])
                assert np.all(side * rel[:, 1] > 0.0)


def test_turn_and_squat():
    turn = motion("turn", 6)
    yaw = np.unwrap(np.arctan2(turn.orientations[:, 0, 1, 0], turn.orientations[:, 0, 0, 0]))
    assert np.ptp(yaw) > np.radians(80)
    squat = motion("squat", 6)
    assert squat.joints[0, 0, 2] - squat.joints[:, 0, 2].min() > 0.2


def test_transformed_moves_everything_rigidly():
    m = motion("sit_down", 1)
    rot = rot_z(np.array(0.7)) @ rot_x(np.array(0.2))
    trans = np.array([2.0, -1.0, 0.5])
    moved = m.transformed(rot, trans)
    np.testing.assert_allclose(moved.joints, m.joints @ rot.T + trans)
    np.testing.assert_allclose(moved.orientations[5, 3], rot @ m.orientations[5, 3])
    np.testing.assert_allclose(moved.props["chair"][:3, 3], rot @ m.props["chair"][:3, 3] + trans)
    back = moved.transformed(rot.T, -rot.T @ trans)
    np.testing.assert_allclose(back.joints, m.joints, atol=1e-12)
    np.testing.assert_allclose(back.orientations, m.orientations, atol=1e-12)
    assert moved.name == m.name and moved.duration == m.duration


def test_mirrored_swaps_left_and_right():
    m = motion("wave", 2)
    mir = mirrored(m)
    np.testing.assert_allclose(mir.joints[:, J["r_wrist"], 1], -m.joints[:, J["l_wrist"], 1])
    np.testing.assert_allclose(mirrored(mir).joints, m.joints)
    np.testing.assert_allclose(mirrored(mir).orientations, m.orientations)
    assert np.all(np.linalg.det(mir.orientations) > 0.999)
    # The mirrored torso still has its left at +y at the start.
    assert mir.orientations[0, 0, 1, 1] > 0.95
