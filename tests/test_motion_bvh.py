"""BVH reader and H-Anim mapping: hand-computed poses, the real mocap files, left and right."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from voodoo_cli.errors import VoodooError
from voodoo_cli.motion.bvh import parse_bvh, read_bvh, to_world
from voodoo_cli.motion.hanim import NAME_MAPS, naming_of, to_hanim
from voodoo_cli.motion.retarget import retarget
from voodoo_cli.motion.subjects import make_subjects
from voodoo_cli.paths import shared_data_dir
from voodoo_cli.skeleton import JOINT_INDEX as J

# Root: 6 channels, position then Z, X, Y rotation. Arm: 3 channels in the order X Y Z (so its
# rotation is Rx @ Ry @ Rz). Hand: 6 channels in an unusual order, position replacing OFFSET.
SMALL = """HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT Arm
  {
    OFFSET 0 10 0
    CHANNELS 3 Xrotation Yrotation Zrotation
    JOINT Hand
    {
      OFFSET 99 99 99
      CHANNELS 6 Yrotation Xposition Yposition Zposition Zrotation Xrotation
      End Site
      {
        OFFSET 0 2 0
      }
    }
    End Site
    {
      OFFSET 1 0 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.04
1 2 3 0 0 90   0 0 90   0 0 5 0 0 0
0 0 0 0 0 0    90 90 0  0 0 5 0 90 0
"""


def test_small_bvh_positions_match_hand_computation():
    clip = parse_bvh(SMALL)
    assert [j.name for j in clip.joints] == ["Hips", "Arm", "Hand"]
    assert clip.fps == pytest.approx(25.0)
    assert clip.channels.shape == (2, 15)
    pos, rot, ends = clip.forward_kinematics()
    # Frame 0: root at (1,2,3) turned 90 deg about Y; Arm turned 90 deg about Z.
    # Arm = root + Ry(90) (0,10,0) = (1,12,3).
    np.testing.assert_allclose(pos[0, 1], [1, 12, 3], atol=1e-9)
    # Hand translation (0,5,0) from its position channels (not OFFSET 99 99 99):
    # Ry(90) Rz(90) (0,5,0) = Ry(90) (-5,0,0) = (0,0,5) -> (1,12,8).
    np.testing.assert_allclose(pos[0, 2], [1, 12, 8], atol=1e-9)
    # Arm's own End Site (1,0,0): Ry(90) Rz(90) (1,0,0) = Ry(90) (0,1,0) = (0,1,0).
    np.testing.assert_allclose(ends[0, 1], [1, 13, 3], atol=1e-9)
    # Frame 1: root at the origin unrotated; Arm Rx(90) Ry(90): channel order X then Y.
    np.testing.assert_allclose(pos[1, 1], [0, 10, 0], atol=1e-9)
    arm = rot[1, 1]
    # Rx(90) Ry(90) maps x -> Rx(90) (0,0,-1) = (0,1,0); the opposite order would give (0,0,-1).
    np.testing.assert_allclose(arm @ [1, 0, 0], [0, 1, 0], atol=1e-9)
    # Hand: translation (0,5,0) from its channels, Arm + Rx(90) Ry(90) (0,5,0) = (0,10,5).
    np.testing.assert_allclose(pos[1, 2], [0, 10, 5], atol=1e-9)
    # Hand rotation Ry(0) Rz(90) Rx(0): its End Site (0,2,0) -> Rz(90) -> (-2,0,0)
    # -> Ry(90) -> (0,0,2) -> Rx(90) -> (0,-2,0); so (0,8,5).
    np.testing.assert_allclose(ends[1, 0], [0, 8, 5], atol=1e-9)


def test_to_world_maps_y_up_to_z_up_in_metres():
    p, r = to_world(np.array([1.0, 2.0, 3.0]), np.eye(3), 0.01)
    np.testing.assert_allclose(p, [0.03, 0.01, 0.02])
    np.testing.assert_allclose(r, np.eye(3))
    # A rotation about BVH Y (up) becomes one about world z.
    c = np.cos(0.3); s = np.sin(0.3)
    ry = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    _, rw = to_world(np.zeros(3), ry, 1.0)
    np.testing.assert_allclose(rw @ [0, 0, 1], [0, 0, 1], atol=1e-12)


@pytest.mark.parametrize("text", [
    "", "HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\n}\n",
    SMALL.replace("Frames: 2", "Frames: 3"),
    SMALL.replace("Yrotation Xposition", "Wrotation Xposition"),
    SMALL.replace("JOINT Hand\n    {", "JOINT Hand\n    {\n    {"),
    SMALL.replace("Frame Time: 0.04", "Frame Time: 0"),
])
def test_malformed_bvh_is_a_voodoo_error(text):
    with pytest.raises(VoodooError):
        parse_bvh(text)


def test_missing_file_is_a_voodoo_error(tmp_path):
    with pytest.raises(VoodooError, match="cannot read"):
        read_bvh(tmp_path / "none.bvh")


def test_unknown_joint_names_are_a_voodoo_error():
    with pytest.raises(VoodooError, match="H-Anim"):
        naming_of(parse_bvh(SMALL))


def _cmu_asf_text() -> str:
    """A standing CMU-ASF-named skeleton in centimetres, facing BVH +Z, left at BVH +X."""
    def leg(side, x):
        return (f"JOINT {side}femur {{ OFFSET {x} -5 0 CHANNELS 3 Zrotation Xrotation Yrotation "
                f"JOINT {side}tibia {{ OFFSET 0 -43 0 CHANNELS 3 Zrotation Xrotation Yrotation "
                f"JOINT {side}foot {{ OFFSET 0 -42 0 CHANNELS 3 Zrotation Xrotation Yrotation "
                f"JOINT {side}toes {{ OFFSET 0 -5 12 CHANNELS 3 Zrotation Xrotation Yrotation "
                "End Site { OFFSET 0 0 3 } } } } }")

    def arm(side, x):
        return (f"JOINT {side}humerus {{ OFFSET {x} -3 0 CHANNELS 3 Zrotation Xrotation Yrotation "
                f"JOINT {side}radius {{ OFFSET 0 -30 0 CHANNELS 3 Zrotation Xrotation Yrotation "
                f"JOINT {side}wrist {{ OFFSET 0 -25 0 CHANNELS 3 Zrotation Xrotation Yrotation "
                "End Site { OFFSET 0 -8 0 } } } }")

    hierarchy = ("HIERARCHY ROOT root { OFFSET 0 0 0 CHANNELS 6 Xposition Yposition Zposition "
                 "Zrotation Xrotation Yrotation " + leg("l", 9) + " " + leg("r", -9)
                 + " JOINT lowerneck { OFFSET 0 50 0 CHANNELS 3 Zrotation Xrotation Yrotation "
                 "JOINT head { OFFSET 0 12 0 CHANNELS 3 Zrotation Xrotation Yrotation } "
                 + arm("l", 18) + " " + arm("r", -18) + " } }")
    channels = 6 + 3 * (2 * 4 + 2 + 2 * 3)
    frame = "0 95 0" + " 0" * (channels - 3)
    return f"{hierarchy}\nMOTION\nFrames: 1\nFrame Time: 0.01\n{frame}\n"


#: Column of the lhumerus Zrotation channel in :func:`_cmu_asf_text` (root 6, two legs of 4
#: joints, lowerneck, head, 3 channels each).
LHUMERUS_Z = 6 + 3 * (2 * 4 + 2)


def test_cmu_asf_names_map_to_hanim_in_world_metres():
    hanim = to_hanim(parse_bvh(_cmu_asf_text()))
    assert hanim.naming == "cmu-asf" and hanim.unit_m == 0.01
    joints = hanim.joints[0]
    np.testing.assert_allclose(joints[J["humanoid_root"]], [0, 0, 0.95], atol=1e-12)
    np.testing.assert_allclose(joints[J["l_hip"]], [0, 0.09, 0.90], atol=1e-12)
    np.testing.assert_allclose(joints[J["r_ankle"]], [0, -0.09, 0.05], atol=1e-12)
    np.testing.assert_allclose(joints[J["l_wrist"]], [0, 0.18, 1.45 - 0.58], atol=1e-12)
    # The head has no End Site: the vertex is estimated 1.6 neck lengths above the head joint.
    np.testing.assert_allclose(joints[J["skullbase"]], [0, 0, 1.57], atol=1e-12)
    np.testing.assert_allclose(joints[J["skull_vertex"]], [0, 0, 1.57 + 1.6 * 0.12], atol=1e-12)
    # Toes in front (+x), i.e. the BVH +Z facing direction.
    np.testing.assert_allclose(hanim.toes[0, 0], [0.12, 0.09, 0.0], atol=1e-12)
    assert hanim.height() == pytest.approx(1.76 + 0.05, abs=0.03)


def test_retarget_keeps_the_clip_bone_directions_with_the_subject_lengths():
    base = parse_bvh(_cmu_asf_text())
    # Ten frames at 10 fps: the left arm rises sideways (about the facing axis) to horizontal.
    frames = np.repeat(base.channels, 10, axis=0)
    frames[:, LHUMERUS_Z] = np.linspace(0.0, 90.0, 10)
    clip = to_hanim(dataclasses.replace(base, channels=frames, frame_time=0.1))
    subject = make_subjects()[9]
    m = retarget(clip, subject, "raise", fps=10.0, duration_s=1.0)
    lengths = subject.bone_lengths()
    # Frame 0 is the neutral stance: every segment oriented as the torso, facing +x.
    np.testing.assert_allclose(m.orientations[0], np.broadcast_to(np.eye(3), (16, 3, 3)),
                               atol=1e-9)
    assert m.joints[0, J["l_ankle"], 2] == pytest.approx(subject.ankle_height_m)
    # Frame 9: the left upper arm and forearm point to the person's left (+y), horizontal.
    last = m.joints[9]
    np.testing.assert_allclose(last[J["l_elbow"]] - last[J["l_shoulder"]],
                               [0, lengths["l_elbow"], 0], atol=1e-9)
    np.testing.assert_allclose(last[J["l_wrist"]] - last[J["l_elbow"]],
                               [0, lengths["l_wrist"], 0], atol=1e-9)
    # The hand follows (it hangs along its -z), the right arm still hangs.
    np.testing.assert_allclose(-m.orientations[9, J["l_wrist"], :, 2], [0, 1, 0], atol=1e-9)
    np.testing.assert_allclose(last[J["r_wrist"]] - last[J["r_shoulder"]],
                               [0, 0, -(lengths["r_elbow"] + lengths["r_wrist"])], atol=1e-9)


def _mocap_files():
    data = shared_data_dir()
    if data is None or not (data / "mocap").is_dir():
        return []
    return sorted((data / "mocap").rglob("*.bvh"))


MOCAP = _mocap_files()
needs_mocap = pytest.mark.skipif(not MOCAP, reason="shared mocap data not present")


def _person_frame(joints):
    """(T,3) forward, left from the hips and shoulders, and up of a clip."""
    left = (joints[:, J["l_hip"]] - joints[:, J["r_hip"]]
            + joints[:, J["l_shoulder"]] - joints[:, J["r_shoulder"]])
    up = joints[:, J["vc7"]] - joints[:, J["humanoid_root"]]
    forward = np.cross(left, up)
    return (forward / np.linalg.norm(forward, axis=1, keepdims=True),
            left / np.linalg.norm(left, axis=1, keepdims=True))


@needs_mocap
@pytest.mark.parametrize("path", MOCAP, ids=lambda p: p.name)
def test_every_mocap_file_parses_and_maps(path):
    clip = read_bvh(path)
    hanim = to_hanim(clip).plausible()
    assert hanim.naming in NAME_MAPS
    assert hanim.joints.shape[1:] == (16, 3) and hanim.joints.shape[0] > 20
    assert np.isfinite(hanim.joints).all()
    # Heights plausible for adults (the Bandai head End Site sits low on the head).
    assert 1.35 < hanim.height() < 2.0
    joints = hanim.joints
    # Upright: the head above the neck base above the pelvis; the feet near the floor level.
    assert np.median(joints[:, J["skull_vertex"], 2] - joints[:, J["vc7"], 2]) > 0.1
    assert np.median(joints[:, J["vc7"], 2] - joints[:, J["humanoid_root"], 2]) > 0.15
    # Left is the person's left: the toes point to the front the hips and shoulders give.
    forward, left = _person_frame(joints)
    toes = hanim.toes - joints[:, [J["l_ankle"], J["r_ankle"]]]
    toes /= np.linalg.norm(toes, axis=2, keepdims=True)
    assert np.median(np.sum(toes * forward[:, None], axis=2)) > 0.3
    # Bone lengths plausible (metres) and left and right alike.
    for a, b, lo, hi in (("l_shoulder", "l_elbow", 0.2, 0.4), ("l_elbow", "l_wrist", 0.18, 0.35),
                         ("l_hip", "l_knee", 0.3, 0.55), ("l_knee", "l_ankle", 0.3, 0.55)):
        left_len = np.linalg.norm(joints[:, J[a]] - joints[:, J[b]], axis=1).mean()
        right_len = np.linalg.norm(joints[:, J["r" + a[1:]]] - joints[:, J["r" + b[1:]]],
                                   axis=1).mean()
        assert lo < left_len < hi
        assert abs(left_len - right_len) < 0.03


@needs_mocap
def test_walking_clips_face_where_they_go_with_left_on_the_left():
    walks = [p for p in MOCAP if "walk_" in p.name or p.name == "16_15.bvh"]
    assert walks
    for path in walks:
        joints = to_hanim(read_bvh(path)).plausible().joints
        travel = joints[-1, 0, :2] - joints[0, 0, :2]
        travel = np.r_[travel / np.linalg.norm(travel), 0.0]
        forward, left = _person_frame(joints)
        assert np.mean(forward @ travel) > 0.7, path.name
        # The person's left (up x travel) is where the l_ joints are.
        person_left = np.cross([0.0, 0.0, 1.0], travel)
        assert np.mean((joints[:, J["l_hip"]] - joints[:, J["r_hip"]]) @ person_left) > 0.1


@needs_mocap
def test_units_are_inferred_per_skeleton():
    by_name = {p.name: p for p in MOCAP}
    if "01_01.bvh" in by_name:
        clip = to_hanim(read_bvh(by_name["01_01.bvh"]))
        assert clip.unit_m == pytest.approx(0.0254 / 0.45)
        # Its first frame is a T-pose reference: the plausible span drops it.
        assert clip.plausible().joints.shape[0] < clip.joints.shape[0]
    bandai = [p for p in MOCAP if p.name.startswith("dataset-1")]
    if bandai:
        assert to_hanim(read_bvh(bandai[0])).unit_m == 0.01
